target_sources(edgevln PRIVATE image-io.cpp image-resize.cpp pooling.cpp preprocess.cpp
                               projector-whitening.cpp vision-encoder.cpp)

target_sources(edgevln PRIVATE actions.cpp append-file.cpp atomic-file.cpp backend-log.cpp file-kind.cpp npy.cpp thread-count.cpp
                               sha256.cpp)

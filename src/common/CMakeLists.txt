target_sources(edgevln PRIVATE actions.cpp append-file.cpp atomic-file.cpp backend-log.cpp npy.cpp sha256.cpp)

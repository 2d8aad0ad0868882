target_sources(edgevln PRIVATE grids.cpp imatrix.cpp quantize.cpp)

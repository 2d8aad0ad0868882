target_sources(edgevln PRIVATE language-model.cpp restricted-head.cpp)

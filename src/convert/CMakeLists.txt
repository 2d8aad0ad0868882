target_sources(edgevln PRIVATE convert.cpp hf-config.cpp safetensors.cpp)

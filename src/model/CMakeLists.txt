target_sources(edgevln PRIVATE backbone-format.cpp gguf-file.cpp gguf-writer.cpp inspect.cpp
                               synth.cpp tensor-encode.cpp
                               tokenizer-copy.cpp weight-scan.cpp)

target_sources(edgevln PRIVATE action-parser.cpp answer-decoder.cpp frame-cache.cpp
                               memory-schedule.cpp step-json.cpp streamvln-driver.cpp
                               streamvln-prompt.cpp trained-options.cpp)

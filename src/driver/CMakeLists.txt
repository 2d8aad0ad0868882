target_sources(edgevln PRIVATE action-parser.cpp answer-decoder.cpp background-worker.cpp
                               faithful-replay.cpp frame-cache.cpp margin-guard.cpp
                               memory-schedule.cpp step-json.cpp strategy.cpp
                               streamvln-driver.cpp streamvln-prompt.cpp trained-options.cpp
                               window-prefix.cpp)

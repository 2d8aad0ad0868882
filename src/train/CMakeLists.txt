target_sources(edgevln PRIVATE adamw.cpp backbone-trainer.cpp checkpoint.cpp llm-export.cpp
                               llm-weights.cpp sequence-check.cpp sequence-segments.cpp
                               training-graph.cpp)

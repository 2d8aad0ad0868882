target_sources(edgevln PRIVATE adamw.cpp backbone-trainer.cpp checkpoint.cpp free-space-frames.cpp
                               imitation-run.cpp
                               llm-export.cpp llm-weights.cpp reference-model.cpp
                               rollout-recorder.cpp sequence-check.cpp sequence-segments.cpp
                               training-graph.cpp vision-whitening.cpp window-collection.cpp
                               window-sequences.cpp)

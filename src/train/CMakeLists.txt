target_sources(edgevln PRIVATE adamw.cpp backbone-trainer.cpp checkpoint.cpp cpu-graphs.cpp differentiable-ops.cpp f32-tensors.cpp
                               free-space-frames.cpp labelled-frames.cpp
                               imitation-run.cpp learning-curve.cpp
                               llm-export.cpp llm-weights.cpp reference-model.cpp
                               rollout-recorder.cpp sequence-check.cpp sequence-segments.cpp
                               projector-graph.cpp training-graph.cpp vision-export.cpp vision-graph.cpp
                               vision-labels.cpp
                               vision-trainer.cpp vision-whitening.cpp window-collection.cpp
                               window-sequences.cpp)

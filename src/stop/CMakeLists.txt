target_sources(edgevln PRIVATE dense.cpp head-config.cpp head-file.cpp head-inputs.cpp
                               head-network.cpp latte-head.cpp mlp-head.cpp stop-head.cpp
                               stop-trigger.cpp collection-file.cpp collector.cpp goal-label.cpp head-dataset.cpp head-graph.cpp
                               head-trainer.cpp rollout-replay.cpp)

edgevln_add_test(train_tests forward_equality_test.cpp free_space_frames_test.cpp gradient_test.cpp
                 training_test.cpp
                 imitation_run_test.cpp vision_training_test.cpp window_sequences_test.cpp)

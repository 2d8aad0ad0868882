edgevln_add_test(train_tests forward-equality-test.cpp free-space-frames-test.cpp gradient-test.cpp
                 training-test.cpp
                 imitation-run-test.cpp projector-training-test.cpp vision-training-test.cpp window-sequences-test.cpp)

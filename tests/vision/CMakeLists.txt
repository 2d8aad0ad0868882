edgevln_add_test(vision_tests pooling-test.cpp image-test.cpp encoder-test.cpp whitening-test.cpp)
set_tests_properties(vision_tests PROPERTIES FIXTURES_REQUIRED resize_fixtures)

find_package(CLI11 REQUIRED)
add_executable(edgevln-cli main.cpp cmd-bench.cpp cmd-eval.cpp cmd-convert.cpp cmd-demo.cpp data-dir.cpp cmd-encode.cpp cmd-inspect.cpp cmd-quantize.cpp cmd-synth.cpp cmd-train-backbone.cpp cmd-train-vision.cpp cmd-whiten-vision.cpp
                           cmd-run.cpp cmd-serve.cpp cmd-stop-head.cpp cmd-turn.cpp cmd-report.cpp driver-eval.cpp model-options.cpp
                           shard-options.cpp turn-runner.cpp)
set_target_properties(edgevln-cli PROPERTIES OUTPUT_NAME edgevln RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
target_include_directories(edgevln-cli PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(edgevln-cli PRIVATE edgevln CLI11::CLI11 nlohmann_json::nlohmann_json)
# The shipped data (demo's model, bench's episode) is found at run time (cli/data-dir.h): the
# build tree's share/edgevln (top-level CMakeLists.txt) or the install prefix's.
edgevln_target_flags(edgevln-cli)

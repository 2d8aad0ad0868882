# EdgeVLN used as an installed library: a standalone project that finds the package.
#   cmake --install build --prefix /opt/edgevln
#   cmake -S examples -B build-example -DCMAKE_PREFIX_PATH=/opt/edgevln
#   cmake --build build-example
#   build-example/drive-frames /opt/edgevln/share/edgevln/reference-model/vision.gguf \
#     /opt/edgevln/share/edgevln/reference-model/llm.gguf /opt/edgevln/share/edgevln/bench-episode
cmake_minimum_required(VERSION 3.18)
project(edgevln-examples LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(EdgeVLN 0.1 REQUIRED)

add_executable(drive-frames drive-frames.cpp)
target_link_libraries(drive-frames PRIVATE EdgeVLN::edgevln)

# libFuzzer targets. Configure with clang:
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -DBAKER_FUZZ=ON -DBAKER_SANITIZE=address,undefined
# (see scripts/fuzz.sh). Everything of ours is built with coverage instrumentation.
add_executable(gltf_fuzz gltf_fuzz.cpp)
target_link_libraries(gltf_fuzz PRIVATE baker_core)
target_link_options(gltf_fuzz PRIVATE -fsanitize=fuzzer)
add_executable(map_fuzz map_fuzz.cpp)
target_link_libraries(map_fuzz PRIVATE baker_core)
target_link_options(map_fuzz PRIVATE -fsanitize=fuzzer)

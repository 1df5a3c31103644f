# Speed measurements (not tests): Google Benchmark for hemicubes per second, and the
# accuracy-versus-time tables in docs/ (ff_accuracy). Run: scripts/bench.sh
find_package(benchmark REQUIRED)
add_executable(hemicube_bench hemicube_bench.cpp)
target_link_libraries(hemicube_bench PRIVATE baker_testlib benchmark::benchmark)
baker_warnings(hemicube_bench)
add_executable(ff_accuracy ff_accuracy.cpp)
target_link_libraries(ff_accuracy PRIVATE baker_testlib)
baker_warnings(ff_accuracy)
add_executable(bsp_bench bsp_bench.cpp)
target_link_libraries(bsp_bench PRIVATE baker_testlib embree)
baker_warnings(bsp_bench)

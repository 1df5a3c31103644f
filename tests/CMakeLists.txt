find_package(GTest REQUIRED)

add_library(baker_testlib STATIC gltf_builder.cpp)
target_link_libraries(baker_testlib PUBLIC baker_core GTest::gtest glm::glm nlohmann_json::nlohmann_json)
target_include_directories(baker_testlib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

# One executable per module; each is one CTest entry (the three that link OpenImageIO to read
# images back pay 0.36 s to load its libraries per process: one process per test case would
# cost more than the tests).
function(baker_test name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE baker_testlib baker_cli GTest::gtest_main ${ARGN})
  baker_warnings(${name})
  add_test(NAME ${name} COMMAND ${name} --gtest_brief=1)
  set_tests_properties(${name} PROPERTIES ENVIRONMENT
    "BAKER_SOURCE_DIR=${PROJECT_SOURCE_DIR};BAKER_SHARED_DIR=${PROJECT_SOURCE_DIR}/../shared"
    LABELS unit)
endfunction()

baker_test(loader_test OpenImageIO::OpenImageIO)
baker_test(common_test)
baker_test(surface_test)
baker_test(patch_test OpenImageIO::OpenImageIO)
baker_test(cli_test)
baker_test(hemicube_test)
baker_test(solver_test)
baker_test(lights_test)
baker_test(bsp_test)
baker_test(lightmap_test OpenImageIO::OpenImageIO TinyGLTF::TinyGLTF)
baker_test(plan_test)
baker_test(seal_test TinyGLTF::TinyGLTF)
baker_test(quake_map_test TinyGLTF::TinyGLTF)
baker_test(reference_test)

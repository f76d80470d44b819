# C++ tests of the core, without Python: GoogleTest (Debian's libgtest-dev), one source per
# kernel family, run by ctest (make ctest).
find_package(GTest REQUIRED)
include(GoogleTest)

file(GLOB CAMPROJ_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(camproj_tests ${CAMPROJ_TEST_SOURCES})
target_link_libraries(camproj_tests PRIVATE camproj_core GTest::gtest GTest::gtest_main)
# the core's private headers (cpp/src/*.hpp): tests compare a kernel's ISA variants directly
target_include_directories(camproj_tests PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src)
target_compile_options(camproj_tests PRIVATE ${CAMPROJ_WARNINGS})
gtest_discover_tests(camproj_tests DISCOVERY_TIMEOUT 60)

cmake_minimum_required(VERSION 3.18)
project(camproj LANGUAGES CXX)

# Release by default: the kernels are per-frame hot paths.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc)
# ViSP 3.5 (Debian 12) or newer (Debian 13); the servo kernels use visp_vs.
find_package(VISP REQUIRED COMPONENTS visp_core visp_vs visp_visual_features)

# pip (scikit-build-core, which defines SKBUILD) builds the Python module; a plain CMake
# build (make ctest) builds the core, the C++ tests and the examples without Python.
if(DEFINED SKBUILD)
  set(_camproj_python_default ON)
else()
  set(_camproj_python_default OFF)
endif()
option(CAMPROJ_BUILD_PYTHON "Build the Python module camproj._core (needs pybind11)"
       ${_camproj_python_default})
option(CAMPROJ_BUILD_TESTS "Build the C++ tests (GoogleTest) and examples, run by ctest" OFF)

set(CAMPROJ_WARNINGS -Wall -Wextra -Wpedantic)

# The C++ core: plain C++17 on Eigen / OpenCV / ViSP, no Python types. A static library
# (position-independent, so that the Python module can link it) that the module, the C++
# tests and the examples all link. Sources: cpp/src/*.cpp and cpp/src/<family>/*.cpp; the
# private headers (simd.hpp, <family>/internal.hpp) stay under cpp/src/.
file(GLOB CAMPROJ_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/src/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/cpp/src/*/*.cpp)
add_library(camproj_core STATIC ${CAMPROJ_CORE_SOURCES})
set_target_properties(camproj_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(camproj_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include)
target_include_directories(camproj_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cpp/src)
# Third-party headers are SYSTEM so that -Wall -Wextra speaks only of our code.
target_include_directories(camproj_core SYSTEM PUBLIC ${VISP_INCLUDE_DIRS} ${OpenCV_INCLUDE_DIRS})
target_link_libraries(camproj_core PUBLIC Eigen3::Eigen ${OpenCV_LIBS} ${VISP_LIBRARIES})
target_compile_options(camproj_core PRIVATE ${CAMPROJ_WARNINGS})
# One rounding per float operation, as the numpy twins do: no fused multiply-add
# contraction anywhere in the core (a -march with FMA would otherwise allow it, and GCC
# contracts by default outside ISO C mode). Set once here, for every core source.
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(camproj_core PRIVATE -ffp-contract=off)
endif()
target_compile_definitions(camproj_core PUBLIC
  CAMPROJ_VISP_VERSION="${VISP_VERSION}" CAMPROJ_OPENCV_VERSION="${OpenCV_VERSION}")

if(CAMPROJ_BUILD_PYTHON)
  find_package(Python REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 CONFIG REQUIRED)
  # The Python module camproj._core: one expose_<family>.cpp per header.
  file(GLOB CAMPROJ_BINDING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bindings/*.cpp)
  pybind11_add_module(_core ${CAMPROJ_BINDING_SOURCES})
  target_link_libraries(_core PRIVATE camproj_core)
  target_compile_options(_core PRIVATE ${CAMPROJ_WARNINGS})
  install(TARGETS _core LIBRARY DESTINATION camproj)
endif()

if(CAMPROJ_BUILD_TESTS)
  enable_testing()
  add_subdirectory(cpp/tests)
  add_subdirectory(cpp/examples)
endif()

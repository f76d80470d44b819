cmake_minimum_required(VERSION 3.18)
project(camproj LANGUAGES CXX)

# Release by default: the kernels are per-frame hot paths.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc)
# ViSP 3.5 (Debian 12) or newer (Debian 13); the servo kernels use visp_vs.
find_package(VISP REQUIRED COMPONENTS visp_core visp_vs visp_visual_features)
find_package(Python REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)

set(CAMPROJ_WARNINGS -Wall -Wextra -Wpedantic)

# The C++ core: plain C++17 on Eigen / OpenCV / ViSP, no Python types.
file(GLOB CAMPROJ_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/src/*.cpp)
add_library(camproj_core STATIC ${CAMPROJ_CORE_SOURCES})
target_include_directories(camproj_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include)
# Third-party headers are SYSTEM so that -Wall -Wextra speaks only of our code.
target_include_directories(camproj_core SYSTEM PUBLIC ${VISP_INCLUDE_DIRS} ${OpenCV_INCLUDE_DIRS})
target_link_libraries(camproj_core PUBLIC Eigen3::Eigen ${OpenCV_LIBS} ${VISP_LIBRARIES})
target_compile_options(camproj_core PRIVATE ${CAMPROJ_WARNINGS})
target_compile_definitions(camproj_core PUBLIC
  CAMPROJ_VISP_VERSION="${VISP_VERSION}" CAMPROJ_OPENCV_VERSION="${OpenCV_VERSION}")

# The Python module camproj._core: one expose_<family>.cpp per header.
file(GLOB CAMPROJ_BINDING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bindings/*.cpp)
pybind11_add_module(_core ${CAMPROJ_BINDING_SOURCES})
target_link_libraries(_core PRIVATE camproj_core)
target_compile_options(_core PRIVATE ${CAMPROJ_WARNINGS})
install(TARGETS _core LIBRARY DESTINATION camproj)

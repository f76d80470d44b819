# Example programs that call the core directly (no Python); ctest runs each (it passes
# when the program exits 0).
add_executable(table_objects table_objects.cpp)
target_link_libraries(table_objects PRIVATE camproj_core)
target_compile_options(table_objects PRIVATE ${CAMPROJ_WARNINGS})
add_test(NAME example.table_objects COMMAND table_objects)

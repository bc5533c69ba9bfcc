add_executable(bench bench.cpp)
target_link_libraries(bench PRIVATE mpm_variants benchmark::benchmark CLI11::CLI11 TBB::tbb)

add_executable(simulate simulate.cpp)
target_link_libraries(simulate PRIVATE mpm_variants CLI11::CLI11 TBB::tbb)

add_library(ctdic_dem
  src/phantom.cpp
)
add_library(ctdic::dem ALIAS ctdic_dem)
target_include_directories(ctdic_dem PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ctdic_dem
  PUBLIC ctdic::dic ctdic_build_flags
  PRIVATE OpenMP::OpenMP_CXX)

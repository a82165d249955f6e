add_library(ctdic_dic
  src/volume.cpp
  src/volume_io.cpp
  src/io_common.cpp
  src/tiff_reader.cpp
  src/tiff_writer.cpp
  src/itk_io.cpp
  src/bspline.cpp
  src/fft_search.cpp
  src/icgn.cpp
  src/icgn_kernels.cpp
  src/simd.cpp
  src/rigid_offset.cpp
  src/grey_levels.cpp
  src/correlation.cpp
  src/box_motion.cpp
  src/box_walls.cpp
  src/field_io.cpp
  src/gaussian.cpp
  src/strain.cpp
  src/vtk_io.cpp
  src/figure.cpp
  src/plot.cpp
  src/section_maps.cpp
  src/png_io.cpp
  src/field_comparison.cpp
)
ctdic_library(ctdic_dic dic)
target_include_directories(ctdic_dic
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(ctdic_dic
  PRIVATE TIFF::TIFF ZLIB::ZLIB ${ITK_LIBRARIES} PkgConfig::FFTW3F Eigen3::Eigen opencv_core opencv_imgproc
    OpenMP::OpenMP_CXX)
# ITK's headers are used only inside itk_io.cpp.
target_include_directories(ctdic_dic SYSTEM PRIVATE ${ITK_INCLUDE_DIRS})

# Internal headers (src/detail) for the fuzz target and white-box tests.
add_library(ctdic_dic_internal INTERFACE)
target_include_directories(ctdic_dic_internal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(ctdic_dic_internal INTERFACE ctdic_dic)

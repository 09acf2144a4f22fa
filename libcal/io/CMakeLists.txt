# cal_io: the calibration document (JSON, schema-validated), atomic file
# writes, SHA-256 provenance and the physical-fixture loader.

# The published schema is compiled into the library so that a deployed
# tracker validates documents without the source tree. Re-configures
# automatically when the schema changes.
set(_schema ${CMAKE_CURRENT_SOURCE_DIR}/calibration-document.schema.json)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_schema})
file(READ ${_schema} CALBENCH_SCHEMA_TEXT)
# A raw string literal cannot contain its own delimiter; refuse rather than
# emit a .cc that silently truncates the schema.
if(CALBENCH_SCHEMA_TEXT MATCHES "\\)calbench_schema\"")
  message(FATAL_ERROR "${_schema} contains the raw-string delimiter")
endif()
configure_file(embedded_schema.cc.in
               ${CMAKE_CURRENT_BINARY_DIR}/generated/embedded_schema.cc @ONLY)

calbench_module(cal_io
  SOURCES document_error.cc lens_model.cc schema_validation.cc
          calibration_document.cc atomic_file.cc sha256.cc provenance.cc
          utc_time.cc fixtures.cc json_format.cc
          camera_model_reader.cc python_literal.cc yaml_text.cc metaimage.cc
          ${CMAKE_CURRENT_BINARY_DIR}/generated/embedded_schema.cc
  DEPS cal_geometry nlohmann_json::nlohmann_json OpenSSL::Crypto)
# zlib: CompressedData in MetaImage volumes (metaimage.cc).
find_package(ZLIB REQUIRED)
target_link_libraries(cal_io PRIVATE ZLIB::ZLIB)
# yaml-cpp reads the OpenCV and ROS camera files; only yaml_text.cc uses it.
find_package(yaml-cpp REQUIRED)
target_link_libraries(cal_io PRIVATE yaml-cpp)
# valijson is header-only with no CMake package on Debian 12; it is an
# implementation detail of schema_validation.cc, hence PRIVATE.
find_path(VALIJSON_INCLUDE_DIR valijson/validator.hpp REQUIRED)
target_include_directories(cal_io PRIVATE ${VALIJSON_INCLUDE_DIR})
# Without this valijson calls abort() on a bad schema instead of throwing.
target_compile_definitions(cal_io PRIVATE VALIJSON_USE_EXCEPTIONS=1
    CALBENCH_GIT_HASH="${CALBENCH_GIT_HASH}"
    CALBENCH_VERSION="${PROJECT_VERSION}")

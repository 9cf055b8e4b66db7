# The container image (docker/Dockerfile), built with podman/buildah and serving a job to the
# host's demctl: scripts/container_test.sh. It builds the whole project again inside the image,
# so it runs only when DEM_CONTAINER_TEST=1 and is reported as skipped otherwise (exit 77);
# README.md, "Run as a container", says how to run it.
add_test(NAME container_image
         COMMAND ${PROJECT_SOURCE_DIR}/scripts/container_test.sh $<TARGET_FILE:demctl>)
set_tests_properties(container_image PROPERTIES
  LABELS container TIMEOUT 2400 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)

# recon/: everything that turns shots into geometry, in six rooms, each its
# own static library. Order inside recon (a room includes only rooms before
# it, and capture/; segment includes sfm only):
#   sfm -> cloud -> segment -> dense -> hull -> measure
#   sfm/      incremental SfM engine, COLMAP database/model/CLI, live pose,
#             the session's model and object volume
#   cloud/    point-cloud I/O, cleanup, manual edits, surface mesh
#   segment/  object masks of the shots: automatic guess, interactive co-segmentation
#   dense/    multi-view stereo (depth maps, fusion) -> a cloud
#   hull/     shape from silhouettes: octree visual hull from masks, its mesh
#   measure/  metric scale, the object's size, exports
# recon never includes guidance/ or ui/; checked by the layering test
# (tests/check_layers.cmake, docs/architecture.md).
add_subdirectory(sfm)
add_subdirectory(cloud)
add_subdirectory(segment)
add_subdirectory(dense)
add_subdirectory(hull)
add_subdirectory(measure)

# The whole of recon for the layers above (ui links it).
add_library(viewsphere_recon INTERFACE)
target_link_libraries(viewsphere_recon INTERFACE
  viewsphere_recon_sfm viewsphere_recon_cloud viewsphere_recon_segment viewsphere_recon_dense viewsphere_recon_hull viewsphere_recon_measure)

# recon/: COLMAP driven as a subprocess, COLMAP models and database.
# Depends on capture/ only; never includes guidance/ or ui/.
add_library(viewsphere_recon INTERFACE)
target_link_libraries(viewsphere_recon INTERFACE viewsphere_capture)

# guidance/: object frame, certainty icosahedron, hints, examinations, triage,
# pair selection. Pure geometry: depends on capture/ types only.
add_library(viewsphere_guidance INTERFACE)
target_link_libraries(viewsphere_guidance INTERFACE viewsphere_capture Eigen3::Eigen)

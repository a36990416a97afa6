# ui/: the top layer. Two rooms on one session controller:
#   session/  the capture loop bound to a session folder (SessionLoop) and the
#             simulated operator run of the demo: what `capture`, `replay`,
#             `resume` and `demo` drive, and what the window will drive.
#             May include: capture/, recon/, guidance/, fixtures/.
#   cli/      the `viewsphere` executable: one CLI11 subcommand per file,
#             binding the Options structs of the lower layers; cli/bench/ holds
#             the benchmarks that are subcommands (`viewsphere bench ...`).
#             May include: everything below, and ui/session/.
#   gui/      the window's drawing (headless GL in tests and `report`; GLFW +
#             Dear ImGui screens); may include ui/session/, never cli/.
add_subdirectory(session)
add_subdirectory(gui)
add_subdirectory(cli)

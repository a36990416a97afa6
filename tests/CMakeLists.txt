# tests/: end-to-end tests of the viewsphere executable and test helpers.
# Unit tests live next to the code they test (foo_test.cc).

<?xml version="1.0" encoding="UTF-8"?>
<!-- Authored: the shape of ctest's JUnit output for three tests (one skipped by
     GTEST_SKIP, one of a suite whose SetUpTestSuite failed, one passed). -->
<testsuite name="(empty)" tests="3" failures="0" disabled="0" skipped="2">
  <testcase name="Data.NeedsCamera" classname="Data.NeedsCamera" time="0.03" status="notrun">
    <skipped message="SKIP_REGULAR_EXPRESSION_MATCHED"/>
    <system-out>[ RUN      ] Data.NeedsCamera
/src/x_test.cc:4: Skipped
no camera on this machine
[  SKIPPED ] Data.NeedsCamera (0 ms)
</system-out>
  </testcase>
  <testcase name="Plain.Passes" classname="Plain.Passes" time="0.01" status="run">
    <system-out>[       OK ] Plain.Passes (0 ms)</system-out>
  </testcase>
</testsuite>

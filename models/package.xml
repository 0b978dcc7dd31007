<?xml version="1.0"?>
<package format="2">
  <name>drake_grasp_models</name>
  <version>0.1.0</version>
  <description>Hand and object models of drake_grasp (URDF/SDFormat with Drake extensions).</description>
  <maintainer email="drake_grasp@example.com">drake_grasp</maintainer>
  <license>BSD-3-Clause</license>
</package>

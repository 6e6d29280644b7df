<?xml version="1.0"?>
<package format="2">
  <name>drake_eddy_models</name>
  <version>0.1.0</version>
  <description>
    Drake models for drake_eddy: the raft with its ArUco marker, the paper's four conductive objects,
    the water tank and the Omnimagnet. Resolved offline through a package map
    (drake_eddy.models_path.add_package); nothing here is fetched.
  </description>
  <maintainer email="drake_eddy@example.com">drake_eddy developers</maintainer>
  <license>BSD-3-Clause</license>
  <export>
    <build_type>other</build_type>
  </export>
</package>

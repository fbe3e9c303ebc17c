<?xml version="1.0"?>
<package format="2"><name>test_meshes</name><version>0.0.0</version><description>Meshes for clearbench's loader tests.</description><maintainer email="dev@example.invalid">clearbench</maintainer><license>Apache-2.0</license></package>

<?xml version="1.0"?>
<package format="2">
  <name>drake_mm</name>
  <version>0.1.0</version>
  <description>Robot descriptions bundled with drake_mm.</description>
  <maintainer email="drake_mm@example.org">drake_mm developers</maintainer>
  <license>BSD-3-Clause</license>
</package>

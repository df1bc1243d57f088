"""Chapter 5 of the report: global path planning in a tessellated configuration space (layer: core)."""

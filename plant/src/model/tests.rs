//! Tests of the floor-plan format, geometry and IDF writer.

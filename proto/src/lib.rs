//! The wire contract between vavswarm nodes (protobuf messages and the zenoh key-expression
//! scheme). It arrives with the swarm (issue 3); nothing depends on it yet.

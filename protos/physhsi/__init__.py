"""Generated gRPC/protobuf code lives in protos/physhsi/v1 (see docs/architecture.md)."""

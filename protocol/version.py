"""Versions: the package release and the wire protocol (bumped on any incompatible message change)."""

PACKAGE_VERSION = "0.1.0"
PROTOCOL_VERSION = 1

"""Failures a link client reports by raising (a refused command is not one: it is a reply with ok:false)."""

from __future__ import annotations


class LinkError(Exception):
    """Base class: anything that went wrong talking to a device."""


class NoReply(LinkError):
    """No reply before the timeout: device absent, unreachable, or the key has no queryable."""


class BadReply(LinkError):
    """A reply arrived but is not a version-1 JSON object, or Zenoh delivered an error reply."""


class DiscoveryError(LinkError):
    """No device id given and not exactly one device found."""

"""Contacts of the whole-body QP: each owns its wrench variables, motion rows and wrench rows."""

from __future__ import annotations

from controller.contacts.sole_contact import SoleContact

__all__ = ["SoleContact"]

"""Semiflexible filaments: Brownian inextensible elastica under local slender-body theory."""

__all__: list[str] = []

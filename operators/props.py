"""Property definitions shared by the operators and the panel's scene settings (one tooltip
each): targets, output, and the sun study's settings."""

from __future__ import annotations

import bpy

TARGETS = [("VISIBLE", "Visible", "Every visible object receives shadows (and casts them)"),
           ("SELECTED", "Selected", "Only the selected objects are split (every visible one casts)"),
           ("ALL", "All", "Every visible object, selected or not")]
OUTPUTS = [("NEW", "New objects", "New objects in the 'Exact Shadows' collection; the sources are hidden"),
           ("REPLACE", "Replace", "Replace the source mesh data (undo restores it)")]

# the settings that the Sun Position extension can provide
FROM_SUN_POSITION = ("date", "latitude", "longitude", "utc_offset", "north_offset")


def study_props() -> dict:
    """The sun study's settings, as annotations for an operator or a property group."""
    P = bpy.props
    return dict(
        date=P.StringProperty(name="Date", default="2027-03-21", description="Day of the study, YYYY-MM-DD"),
        start=P.StringProperty(name="Start", default="08:00", description="First step, local clock HH:MM"),
        end=P.StringProperty(name="End", default="16:00", description="Last step, local clock HH:MM"),
        step=P.FloatProperty(name="Step (min)", default=30.0, min=1.0, max=720.0,
                             description="Minutes between two steps"),
        latitude=P.FloatProperty(name="Latitude", default=51.5, min=-90.0, max=90.0,
                                 description="Degrees, north positive"),
        longitude=P.FloatProperty(name="Longitude", default=-0.13, min=-180.0, max=180.0,
                                  description="Degrees, east positive"),
        utc_offset=P.FloatProperty(name="UTC offset", default=0.0, min=-14.0, max=14.0,
                                   description="Hours the local clock is ahead of UTC (summer time in)"),
        north_offset=P.FloatProperty(name="North offset", default=0.0, min=-360.0, max=360.0,
                                     description="Degrees from +Y to true north, clockwise seen from above"),
        min_hours=P.FloatProperty(name="Minimum hours", default=2.0, min=0.0,
                                  description="The report's threshold: area with at least this much sun"),
        targets=P.EnumProperty(name="Receivers", description="Which objects are split and reported",
                               items=TARGETS, default="VISIBLE"),
        per_step=P.BoolProperty(name="Flag per step", default=False,
                                description="Also a FACE BOOLEAN attribute per step (shadow_lit_0900, ...)"),
        csv=P.StringProperty(name="CSV", subtype="FILE_PATH", description="Report file (empty: none)"),
        dxf=P.StringProperty(name="DXF", subtype="FILE_PATH", description="Plan drawing (empty: none)"),
        svg=P.StringProperty(name="SVG", subtype="FILE_PATH", description="Plan drawing (empty: none)"),
    )

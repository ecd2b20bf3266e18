"""GR00T interchange: GR00T-flavoured LeRobot v2.1 export and import (meta/modality.json)."""

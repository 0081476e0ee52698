"""control: load tracking (6)-(9), quad-rotor tracking (23)-(32) and the adaptive element."""

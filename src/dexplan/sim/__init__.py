"""MuJoCo replays of dexplan predictions (extra ``dexplan[sim]``)."""

"""APRIL active sensing: the SenseFeature action server and its pure sequences (guarded and
compliant motions, the strategies of Fig. 3 and 4, the goal runner)."""

"""APRIL recognition: which model of the library an object is and where it stands, from
sensed features and the geometric constraints between them (an interpretation tree with a
null branch, statistical gates), and what to sense next."""

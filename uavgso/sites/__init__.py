"""Real sites: buildings and no-fly zones from GeoJSON and QGroundControl fences, planned at kilometre scale."""

// Guidance benchmark (simulated operator): owned by the guidance engineer.

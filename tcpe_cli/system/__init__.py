"""What every layer may use of the operating system: atomic files and output sets
(:mod:`.files`), cores and signals (:mod:`.process`)."""

"""`python -m parsph CASE ...`: see parsph.cli."""
from parsph.cli import main

if __name__ == "__main__":
    raise SystemExit(main())

from fourarm.cli import main

raise SystemExit(main())

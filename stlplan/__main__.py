from stlplan.cli import main

raise SystemExit(main())

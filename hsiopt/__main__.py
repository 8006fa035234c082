from hsiopt.cli import main

raise SystemExit(main())

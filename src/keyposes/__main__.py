from keyposes.cli import main

raise SystemExit(main())

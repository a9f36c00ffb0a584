"""Design tools: linear models and FMU linearisation (``linearize``), the VSSVS design procedure of
paper 002 (``vssvs``), and the closed-form results of the papers."""

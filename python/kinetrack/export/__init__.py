"""Exports of kinetrack's results to other systems' formats: FHIR R4 (`fhir`: daily
observations, devices and alerts for a record system), Lab Streaming Layer (`lsl`: live signals
beside a lab's other instruments) and EDF (`edf`)."""
